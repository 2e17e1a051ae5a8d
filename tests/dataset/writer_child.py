"""Child process for the SIGKILL test: writes 4-step episodes forever, reporting progress on stdout.

argv: STORE SEED [PAUSE_EPISODE PAUSE_STEP] - with a pause point it blocks on stdin once that many
steps of the PAUSE_EPISODE-th episode it writes are on disk, so the kill lands mid-episode.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import dataset_synth  # noqa: E402

from racer_real.dataset import EpisodeStore  # noqa: E402

store = EpisodeStore(sys.argv[1], create=True)
rng = np.random.default_rng(int(sys.argv[2]))
pause = (int(sys.argv[3]), int(sys.argv[4])) if len(sys.argv) > 4 else None
episode = 0
while True:
    with store.writer(dataset_synth.info()) as writer:
        for step in dataset_synth.steps(rng, 4):
            writer.add_step(step)
            print(f"step {episode} {writer.num_steps}", flush=True)
            if pause == (episode, writer.num_steps):
                sys.stdin.readline()  # the parent never answers: it kills us here
        print(f"committed {writer.commit()}", flush=True)
    episode += 1
