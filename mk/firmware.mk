# firmware rules: filled in by the firmware work.
