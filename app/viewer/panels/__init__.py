"""One file a tab of the panel: each builds its inputs and keeps them in step with the state."""
