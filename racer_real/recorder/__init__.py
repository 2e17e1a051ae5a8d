"""Recording demos and guided failure-recovery rollouts into the episode store (docs/recording.md).

`protocol` is the procedure shared by the twin and the real arm, `operator` the interface of whoever
moves the arm, `sim` the twin's scripted operator and `console` the terminal console for a real Panda.
"""
