"""teachrl: teach a robot a task by demonstration, relational Q-learning and live human feedback.

The package follows the paper "Human Interaction for Effective Reinforcement Learning":
demonstrations are abstracted into relational states and actions (:mod:`teachrl.core`),
learned with rQ-learning, and corrected live by a teacher (:mod:`teachrl.teachers`).
"""

__version__ = "0.1.0"
