"""The ROS 2 glue: the only code (with nodes/) that imports rclpy or message packages."""
