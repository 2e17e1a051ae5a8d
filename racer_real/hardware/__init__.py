"""Hardware backends: the Panda through franky-control and the RealSense D455 through pyrealsense2.

Import the submodules directly (`racer_real.hardware.franky_arm`, `...realsense_camera`); they load
franky / pyrealsense2 only when a device is opened, so the package imports without the `real` extra.
"""
