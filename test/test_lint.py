"""The ament linters, as on a ROS build farm: ament_flake8 and ament_pep257 on the package."""

import os

from ament_flake8.main import main_with_errors
from ament_pep257.main import main as pep257_main
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATHS = [os.path.join(ROOT, p) for p in ('scope_ros', 'test', 'launch', 'setup.py')]


@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, f'ament_flake8 found {len(errors)} errors:\n' + '\n'.join(errors)


@pytest.mark.linter
def test_pep257():
    assert pep257_main(argv=PATHS) == 0, 'ament_pep257 found errors (see the output above)'
