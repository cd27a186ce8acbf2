"""Errors that are the user's to fix: the CLI prints them as one line and exits 2."""

from __future__ import annotations

from deploy.foxglove_live import FoxgloveError
from deploy.recording import RecordingError
from deploy.trials import TrialError
from protocol.transport.security import SecurityError
from protocol.transport.session import SessionError
from world_sim.node import StartupError
from world_sim.scenario import ScenarioError
from world_sim.worldfile import WorldFileError

USER_ERRORS: tuple[type[Exception], ...] = (
    TrialError,
    ScenarioError,
    WorldFileError,
    FileNotFoundError,
    SessionError,
    SecurityError,
    RecordingError,
    FoxgloveError,
    StartupError,
    TimeoutError,
)
