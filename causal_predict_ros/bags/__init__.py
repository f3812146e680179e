"""rosbag2 bags without ROS: reading, writing, track formats, conversion to datasets and replay scoring.

Everything here is plain Python on ``rosbags``; the ROS side of bags (record, play) is in nodes/.
"""
