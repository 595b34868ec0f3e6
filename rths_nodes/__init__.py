"""rths_nodes: virtual real-time hybrid simulation of a moored wave energy converter.

Cores (no ROS): body, rate_transition, predictor, mooring, actuator, motor_model, clock.
Nodes (rclpy wrappers): rths_nodes.nodes.  One-process stepping: rths_nodes.engine.
"""
import os
import sys

# The PyPI ROS 2 wheels install into this interpreter's prefix; make it the ament prefix when
# no ROS environment has been sourced, so ament_index lookups (message definitions, ros2 run
# style executable resolution) work in a plain venv.
if not os.environ.get('AMENT_PREFIX_PATH'):
    os.environ['AMENT_PREFIX_PATH'] = sys.prefix
