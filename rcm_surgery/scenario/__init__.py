"""The scenario files, read without a simulator: scene (config/scene.yaml), marker board, tasks
(config/tasks.yaml) and experiments (config/experiments/*.yaml).

Loading these imports neither MuJoCo nor OpenCV nor rclpy, so that the analysis, the vision
node and the experiment runner read the same files with the same code (docs/architecture.md).
"""
