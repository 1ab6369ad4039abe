"""The autopilot as C firmware (C99, float32, no heap): the same estimator, flight control
systems and mixer as firmware_stub, built for the host (a drop-in for pil-fw and a binding for
block-by-block tests) and for a Cortex-M4F (STM32F405 under QEMU's netduinoplus2).

``firmware/core/fw_core.h`` is the contract between the core (the mathematics) and the platform
(MAVLink endpoint, host executable, target). This package never imports pil_bench.
"""
