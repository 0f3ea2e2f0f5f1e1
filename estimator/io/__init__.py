"""Readers and writers of the project's files (docs/formats.md). Readers validate and name the
file, line and column of what is wrong."""

from estimator.io.poses import Poses, read_poses, write_poses
from estimator.io.recording import Recording, read_recording, write_recording

__all__ = ["Poses", "Recording", "read_poses", "read_recording", "write_poses",
           "write_recording"]
