"""Thin rclpy shells around the planning core and the fleet logic: one node per module, plus
``common`` (names, QoS, parameters, main) and ``convert`` (message conversions)."""
