"""teacher_student_env: the Continuous Teacher-Student framework (Portelas et al., CoRL 2019).

Core pieces importable with numpy, scipy and scikit-learn alone; torch, Box2D, pymunk and
ray are imported only by the modules that need them.
"""

from .registration import register_envs
from .spaces import make_task_space
from .student import Student
from .teacher import Teacher

register_envs()

__version__ = "0.1.0"

__all__ = ["Teacher", "Student", "make_task_space", "__version__"]
