"""``bench``: the speed and memory figures, each beside its baseline in the same run (the app,
the compiled loop, the engine, studies). It sits above the app it measures: nothing imports it
but the command line."""
