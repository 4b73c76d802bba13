"""What a run shows: one event stream fed to a live view, a recording and a report.

- `events`: the event model (poses, tile changes, allocations, scans, images, robot states,
  run-log records, behaviour transitions) and the in-memory `EventLog`;
- `foxglove_sink`: the events as Foxglove messages, served live over WebSocket and written to
  MCAP from one foxglove-sdk Context; `recording` reads an MCAP back, up to a tear;
- `report`, `tables`, `figures`: the self-contained HTML report (section 6's tables);
- `from_runlog`, `from_world`, `behaviour_events`: the stream made from a run log (as written
  or after the run), from the simulated lab's World, and from behaviour machines;
- `views.RunViews`: all of it for one run, opened before it starts and finished at its end.
"""
