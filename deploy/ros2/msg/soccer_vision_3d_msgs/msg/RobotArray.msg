# An array of robots with a header for global reference.
# This msg type is used to publish all robots detected.

std_msgs/Header header
soccer_vision_3d_msgs/Robot[]  robots
