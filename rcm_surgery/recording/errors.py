"""The one error type of the recording package: a bag that cannot be written or read as asked."""


class BagError(Exception):
    """A bag path, file or selection that cannot be used; the message says why."""
