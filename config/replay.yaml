# replay: republishes a bag with its original timing and publishes /clock (docs/architecture.md).
# Start: scripts/replay.sh BAG_DIR [--ros-args -p rate:=2.0]; exits when the bag is done (unless loop).
replay:
  ros__parameters:
    bag: ""                        # bag directory or .mcap file (scripts/replay.sh takes it as first argument)
    rate: 1.0                      # speed factor
    topics: []                     # [] = every topic of the bag
    exclude_topics: []
    loop: false
    start_paused: false            # then call ~/resume (std_srvs/Trigger); ~/pause holds playback
    start_delay: 0.5               # wall s before the first message, for discovery
    clock: true                    # publish /clock with the bag's time; a recorded /clock is then not replayed
    clock_rate_hz: 100.0
