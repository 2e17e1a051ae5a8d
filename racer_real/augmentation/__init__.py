"""Failure-recovery augmentation in the Drake twin (rollouts, catastrophe detection, the store-wide run)."""
