"""The RACER supervisor: a vision-language model that assesses the last step and writes the next instruction."""

from racer_real.supervisor.config import SupervisorConfig, load_supervisor_config
from racer_real.supervisor.data import SupervisorSample, samples_from_episode, samples_from_episodes
from racer_real.supervisor.infer import Supervisor
from racer_real.supervisor.train import TrainResult, train_supervisor

__all__ = ["SupervisorConfig", "load_supervisor_config", "SupervisorSample", "samples_from_episode",
           "samples_from_episodes", "Supervisor", "TrainResult", "train_supervisor"]
