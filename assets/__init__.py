"""The crane's MJCF, installed as package data of crane_mj.assets."""
