from glob import glob

from setuptools import find_packages, setup

package_name = 'gnss_ins_fusion'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'rosbags'],
    extras_require={'test': ['pytest', 'hypothesis', 'flake8']},
    zip_safe=True,
    maintainer='gnss_ins_fusion maintainers',
    maintainer_email='nav@gnss-ins-fusion.invalid',
    description='GNSS/INS integration with an error-state EKF for ROS 2 Jazzy.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'gnss-ins-fusion = gnss_ins_fusion.apps.cli:main',
            'fusion_node = gnss_ins_fusion.ros.entry:fusion_node',
            'integrity_monitor = gnss_ins_fusion.ros.entry:integrity_monitor',
        ],
    },
)
