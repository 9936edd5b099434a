"""Install termes_ros: the Python package, its commands and its ROS share files.

Two ways in, one file: colcon (ament_python) installs the node executables to
``lib/termes_ros`` (see setup.cfg) so ``ros2 run termes_ros planner`` finds them; ``pip install``
(what ``make`` does in .venv) puts the same commands on .venv/bin. The version is read from
package.xml so the two manifests cannot disagree.
"""

from glob import glob
import os
from xml.etree import ElementTree

from setuptools import find_packages, setup

PACKAGE = 'termes_ros'
HERE = os.path.dirname(os.path.abspath(__file__))
NODES = ('planner', 'coordinator', 'agent', 'world')


def files(pattern: str) -> list[str]:
    """Regular files matching ``pattern`` relative to this directory, sorted."""
    return sorted(p for p in glob(pattern, root_dir=HERE) if os.path.isfile(os.path.join(HERE, p)))


setup(
    name=PACKAGE,
    version=ElementTree.parse(os.path.join(HERE, 'package.xml')).findtext('version'),
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', files('launch/*.py')),
        ('share/' + PACKAGE + '/config', files('config/*.yaml') + files('config/*.xml')),
        ('share/' + PACKAGE + '/config/structures', files('config/structures/*')),
        ('share/' + PACKAGE + '/config/peers', files('config/peers/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='termes_ros maintainers',
    maintainer_email='maintainer@termes-ros.org',
    description='Plan and run TERMES-style block construction with teams of ROS 2 robots.',
    license='Apache-2.0',
    python_requires='>=3.11',
    entry_points={
        'console_scripts': ['termes = termes_ros.cli.main:main'] + [
            f'{node} = termes_ros.nodes.{node}:main' for node in NODES
        ],
    },
)
