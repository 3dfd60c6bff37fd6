"""Viewing: the meshcat scene of an aimed instrument or robot, the loopback server, pages, plots."""
