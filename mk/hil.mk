# hil rules: filled in by the hil work.
