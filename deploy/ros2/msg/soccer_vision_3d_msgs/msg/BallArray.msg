# An array of balls with a header for global reference.
# This msg type is used to publish all balls detected.

std_msgs/Header header
soccer_vision_3d_msgs/Ball[] balls
