# recorder: rosbag2 bag directory (metadata.yaml + MCAP) of the running graph (docs/architecture.md).
# Start: scripts/recorder.sh [--ros-args -p output:=runs/exp1_{stamp}]; stop with Ctrl-C (SIGINT/SIGTERM
# finish the bag). After a hard kill: rcm-bag-repair BAG_DIR.
recorder:
  ros__parameters:
    output: runs/bag_{stamp}       # created, never overwritten; {stamp} = local start time
    topics: []                     # [] = every topic with publishers, discovered at run time (ros2 bag record -a)
    # Raw images are not recorded (2.7 MB each, ~80 MB per sim s at 30 Hz): their compressed twins are,
    # camera/image_raw/compressed and vision/feedback/compressed (JPEG, 5 Hz: camera.yaml, vision.yaml).
    exclude_topics: [/parameter_events, /camera/image_raw, /vision/feedback]
    include_hidden: false          # hidden topics (/_..., action and service-event topics)
    image_rate_hz: 5.0             # Image and CompressedImage topics at most this often (Hz of the recording clock); 0 = all
    discovery_period: 0.1          # wall s between looks for new topics
    take_period: 0.01              # wall s between takes of what the subscriptions queued (batch, no per-message dispatch)
    chunk_size: 1048576            # bytes per MCAP chunk
    flush_period: 1.0              # wall s between chunk flushes = what a hard kill may lose at most
    compression: none              # MCAP chunk compression: none | zstd | lz4
    queue_depth: 1000              # subscription depth per topic (2 s at 500 Hz)
    use_sim_time: true             # log times on the driver's /clock (docs/architecture.md, "Timing")
    niceness: 5                   # nice value of the process: best effort: the control processes come first (5: it must keep up with 500 Hz)
