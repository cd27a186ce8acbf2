"""ROS 2 over rmw_zenoh without ROS: the wire format (`format`), relink messages as ROS messages
(`convert`), the live bridge (`bridge`) and the rosbag2 export (`bag`). `rosbags` is imported
only here, so that no node process pays for it."""
