"""rosbag2 bags of testbed runs, without a ROS install (the ``rosbags`` library).

* :mod:`.contract`: the topics recorded by default (the whole topic contract), their types and
  the QoS their publishers offer;
* :mod:`.qos`: QoS profiles as plain values, to and from rosbags' and rclpy's forms;
* :mod:`.writer`: :class:`~.writer.BagWriter`, MCAP (default) or sqlite3, metadata version 9,
  Jazzy message definitions and type hashes, offered QoS per topic;
* :mod:`.reader`: :func:`~.reader.open_bag` for bag directories and single ``.mcap``/``.db3``
  files, also those of ``ros2 bag record``; damage is reported, never silently dropped;
* :mod:`.schedule`: the player's timing (rate factor, topic selection, remapping);
* :mod:`.replay`: the deterministic replay of a bag's inputs through the controller core;
* :mod:`.evaluate`: a bag's tracking metrics, the same as the scenario command's.

None of these import rclpy; the recorder and player nodes are in :mod:`testbed_bringup.nodes`.
"""
