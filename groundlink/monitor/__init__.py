"""The operator's monitor: a textual TUI (:mod:`groundlink.monitor.app`) or plain text."""
