"""Operator panel of the exo suite: a web page and an HTTP API for the people beside the patient.

rclpy-free core: ``access`` (token file, bearer and origin checks), ``view`` (the graph's state as
the page shows it), ``api`` (the aiohttp application over an ``Actions`` interface), ``files``
(where the page's files are). ROS 2 shell: ``panel_node`` (``ros2 run exo_panel exo_panel``).
"""
