"""What a run shows: one event stream (`events`) fed to the live view and the MCAP recording
(`foxglove_sink`) and to the HTML report (`report`); `from_runlog` makes the stream from a run
log, as it is written or after the run."""
