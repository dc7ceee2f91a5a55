# Describes a detected ball from vision modules, in 3d coordinates.

# Center point of the ball (in meters)
geometry_msgs/Point center

# Confidence that the detected object is a ball
soccer_vision_attribute_msgs/Confidence confidence
