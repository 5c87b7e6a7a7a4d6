"""The one job engine every task type runs through (episodes, verifications, optimisation episodes)."""
