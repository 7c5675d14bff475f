"""Bags (rosbags only here): reading, writing, replay, the offline monitor, converters."""
