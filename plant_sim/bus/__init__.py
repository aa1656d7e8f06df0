"""The bus: the CAN codec read from the DBC, candump traces, ECU_Status fault-flag names."""
