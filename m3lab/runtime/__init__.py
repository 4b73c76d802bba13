"""What a process that commands devices needs around it: fail-safe exits, motion permission,
and (later) the one-robot process itself."""
