# mcu rules: filled in by the mcu work.
