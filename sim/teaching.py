"""What a distillation's student needs of its teacher, decided on their two configs alone.

`distill` refuses a pair that fails here before it builds an environment, and the platform's config check
(``python -m sim.check_config``) refuses the same pair when a training job is submitted, so a student its teacher
cannot teach is a 422 at the API and not a failed job. Nothing here loads MuJoCo or torch.
"""

from __future__ import annotations

import dataclasses

from sim.config import ConfigError, RunConfig


def relearns_control(student: RunConfig, teacher: RunConfig) -> bool:
    """Whether the student learns the teacher's excitations under absolute control from a teacher under relative
    control (eq. 2): every other control setting the same. Such a student may observe what the teacher does."""
    return (
        teacher.control.mode == "relative"
        and student.control.mode == "absolute"
        and dataclasses.replace(student.control, mode="relative") == teacher.control
    )


def check_student(student: RunConfig, teacher: RunConfig, reference: str) -> None:
    """Raise `ConfigError` saying what to change when ``teacher`` (named ``reference``) cannot teach ``student``:
    another task, rate or control; a teacher that sees; a student with nothing to learn."""
    if teacher.perception.vision is not None or teacher.perception.fovea is not None:
        raise ConfigError(f"the teacher {reference!r} sees through the eye itself; distil from a privileged user")
    problems = []
    if teacher.task != student.task:
        problems.append(f"the teacher does {teacher.task!r}, the student {student.task!r}")
    if teacher.action_rate_hz != student.action_rate_hz:
        problems.append(
            f"the teacher acts at {teacher.action_rate_hz:g} Hz, the student at {student.action_rate_hz:g} Hz "
            f"(set action_rate_hz = {teacher.action_rate_hz:g})"
        )
    relearns = relearns_control(student, teacher)
    if teacher.control != student.control and not relearns:
        problems.append(
            "the teacher's [control] differs from the student's (copy the teacher's; a student may differ only "
            'in control.mode = "absolute" under a relative teacher)'
        )
    if problems:
        raise ConfigError("the student cannot learn from this teacher: " + "; ".join(problems))
    if student.perception.target and not relearns:
        raise ConfigError("the student observes the target directly (perception.target = true): nothing to distil")
    learns = student.distillation.learns if student.distillation else "actions"
    if relearns and learns == "target":
        raise ConfigError('a student under absolute control learns the teacher\'s excitations: set learns = "actions"')
    if relearns and not teacher.perception.proprioception:
        raise ConfigError(
            "the teacher does not observe its activations (perception.proprioception): its relative "
            "actions cannot be turned into excitations"
        )
