"""The pure layers import and work with rclpy unavailable."""

from __future__ import annotations

import subprocess
import sys

BLOCK_ROS = """
import sys
class _NoRos:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {'rclpy', 'rosidl_runtime_py', 'std_msgs'}:
            raise ImportError('rclpy is unavailable in this test: ' + name)
        return None
sys.meta_path.insert(0, _NoRos())
try:
    import rclpy
except ImportError:
    pass
else:
    raise SystemExit('the blocker did not block rclpy')
import bha_advisor.model as m
import bha_advisor.config, bha_advisor.cli
s = m.solve_dimensionless(0.15, 0.15, 0.55, 0.15, 0.425, 75.0, 0.04, 6.0, 14.0, 0.5, 0.4)
assert s.kappa > 0
leaked = [k for k in sys.modules if k.split('.')[0] == 'rclpy']
assert not leaked, leaked
print('ok')
"""


def test_model_imports_without_rclpy() -> None:
    res = subprocess.run([sys.executable, "-c", BLOCK_ROS], capture_output=True, text=True, timeout=60,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"
