"""The graph's topics: name, message type, who publishes and who subscribes (DESIGN §1, §5).

Names are relative so that a run can be put under a namespace.  Every loop topic uses
LOOP_QOS: reliable, keep-last with a depth far beyond what the barrier lets pile up, so no
step is ever dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

STEP = 'rths/step'
STEP_DONE = 'rths/step_done'
EVENT = 'rths/event'
BODY_STATE = 'target/body_state'
FAIRLEAD_STATE = 'host/fairlead_state'
FAIRLEAD_FORCE = 'host/fairlead_force'
FORCE_COMMAND = 'target/force_command'
ACTUATOR_STATE = 'target/actuator_state'
BODY_WRENCH = 'target/body_wrench'

QOS_DEPTH = 2000


@dataclass(frozen=True)
class Topic:
    name: str
    type_name: str                  # 'package/msg/Type'
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]    # besides the recorder, which subscribes to everything


TOPICS: dict[str, Topic] = {t.name: t for t in (
    Topic(STEP, 'rths_interfaces/msg/Step', ('clock',), ('wec_body',)),
    Topic(STEP_DONE, 'rths_interfaces/msg/StepDone',      # the others: readiness only
          ('wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder'), ('clock',)),
    Topic(EVENT, 'rths_interfaces/msg/RunEvent',
          ('clock', 'wec_body', 'rate_transition', 'mooring', 'actuator', 'recorder'),
          ('clock', 'wec_body', 'rate_transition', 'mooring', 'actuator')),
    Topic(BODY_STATE, 'rths_interfaces/msg/BodyState', ('wec_body',),
          ('rate_transition', 'actuator', 'clock')),
    Topic(FAIRLEAD_STATE, 'rths_interfaces/msg/FairleadState', ('rate_transition',),
          ('mooring',)),
    Topic(FAIRLEAD_FORCE, 'rths_interfaces/msg/FairleadForce', ('mooring',),
          ('rate_transition', 'clock')),
    Topic(FORCE_COMMAND, 'rths_interfaces/msg/ForceCommand', ('rate_transition',),
          ('actuator', 'clock')),
    Topic(ACTUATOR_STATE, 'rths_interfaces/msg/ActuatorState', ('actuator',), ()),
    Topic(BODY_WRENCH, 'rths_interfaces/msg/BodyWrench', ('actuator',), ('wec_body', 'clock')),
)}

# Topics that carry the simulation itself (compared for determinism).
DATA_TOPICS = (BODY_STATE, FAIRLEAD_STATE, FAIRLEAD_FORCE, FORCE_COMMAND, ACTUATOR_STATE,
               BODY_WRENCH)


def message_class(type_name: str):
    """The Python class of a 'package/msg/Type' name."""
    import importlib
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)
