"""The Fast DDS profile every rths process runs with (config/fastdds_profile.xml, where the
settings and their reasons are written), put in force before rclpy starts."""
from __future__ import annotations

import os
from collections.abc import MutableMapping

from ..config import CONFIG_DIR

PROFILE = CONFIG_DIR / 'fastdds_profile.xml'
# Fast DDS 2.x reads the first; 3.x (ROS 2 after Jazzy) the second
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def use_profile(environ: MutableMapping[str, str] = os.environ) -> str:
    """Point Fast DDS at PROFILE unless `environ` already names a profiles file (the user's
    own settings win); returns the file in force.  Must run before rclpy.init."""
    for name in PROFILE_VARIABLES:
        if environ.get(name):
            return environ[name]
    environ[PROFILE_VARIABLES[0]] = str(PROFILE)
    return str(PROFILE)
