"""pyserial URL handlers of the emulated vehicle: `sim://` (protocol_sim), found the way
pyserial finds its own (`serial.protocol_handler_packages`), through the entry point group
`scamp.port_handlers` that this package declares."""
