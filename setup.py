"""Install scope_ros as an ament_python package."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'scope_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.rviz')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='scope_ros maintainers',
    maintainer_email='maintainers@scope-ros.dev',
    description='SCOPE convex shape planning for deformable linear objects, as ROS 2 nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'planner = scope_ros.ros.planner_node:main',
            'mock_gripper = scope_ros.ros.mock_gripper_node:main',
            'send_target = scope_ros.tools.send_target:main',
            'demo = scope_ros.tools.demo:main',
            'benchmark = scope_ros.tools.benchmark:main',
        ],
    },
)
