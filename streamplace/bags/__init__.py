"""A robot's own recordings: ROS 1 ``.bag`` files, rosbag2 folders or ``.mcap``/``.db3``
files (through rosbags), and MCAP files of another tool with Foxglove image messages.

- :mod:`.messages`: the neutral message types every reader yields;
- :mod:`.recording` (ROS, with :mod:`.recording_checks`: damage and what a folder lacks)
  and :mod:`.foxglove` (Foxglove MCAP, with :mod:`.foxglove_records`: its index or a scan,
  and :mod:`.foxglove_decode`: each message): readers; :mod:`.source` opens either;
- :mod:`.images`: a picture (compressed or raw) to the JPEG bytes the classifier reads;
- :mod:`.rooms`: ``ROOMS.csv``, a drive's room labels by time interval (:mod:`.intervals`:
  what every interval must satisfy);
- :mod:`.frames`: topic choice, and the frames joined by time with pose, odometry, label;
- :mod:`.importer`: ``pack`` of a recording into a streamplace log (:mod:`.window`: its
  ``--start``/``--end``/``--max-frames``);
- :mod:`.direct`: a recording read as the log ``pack`` would write, without writing it
  (``replay``, ``train`` and ``view`` read recordings so);
- :mod:`.inspect`: ``info`` of a recording;
- :mod:`.export`: a COLD sequence folder written as a ROS recording (``streamplace export``;
  :mod:`.export_checks`: its outputs, :mod:`.export_messages`: its messages).
"""
