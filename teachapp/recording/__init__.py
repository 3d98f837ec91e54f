"""Demonstration recordings: MCAP files (ROS 2 profile) the robotics ecosystem opens.

- ``records``   the TickRecord / WaypointRecord / EventRecord contract with the control loop
- ``writer``    DemoRecorder: a TickSink writing NAME.mcap.part → NAME.mcap off the control thread,
  made of ``record_queue`` (control thread: decimate, copy, queue or drop), ``mcap_sink``
  (writer thread: the MCAP messages), ``part_file`` (the .part: lock, fsync, storage
  failures, the final rename) and ``stats`` (counts, time per mode, the summary)
- ``reader``    load_recording: every tick, waypoint, event and the metadata, decoded
- ``recover``   a .part or truncated file → a finished file
- ``paths``     safe, unique recording names; leftover .part files
- ``info``      the fast overview of ``teachapp info`` (summary and index)
- ``standing``  which waypoints stand (withdrawn ones out): one rule for every reader
- ``export``    the standing waypoints as JSON or CSV
- ``rosbag2``   an optional rosbag2 metadata.yaml
- ``metadata``  the metadata records (names, the ones a recording starts with)
- ``tick_encoding``  the per-tick messages encoded fast (packed tick, TickEncoder)
- ``mcap_append``    a tick's MCAP Message records appended to the open chunk at once
- ``topics``, ``messages``, ``cdr``, ``msgdefs``, ``frames``, ``markers``, ``scan``, ``index``:
  the file format (``docs/recording-format.md``)
"""
