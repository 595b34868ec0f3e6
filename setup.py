from glob import glob

from setuptools import find_packages, setup

package_name = 'rths_nodes'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config',
         glob('config/*.yaml') + glob('config/*.txt') + glob('config/*.csv')
         + glob('config/*.nc') + glob('config/*.xml')),
        ('share/' + package_name + '/config/studies', glob('config/studies/*.yaml')),
    ],
    package_data={package_name: ['diagnosis/models/*.yaml']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rths_nodes developers',
    maintainer_email='rths@example.org',
    description='Virtual real-time hybrid simulation of a moored wave energy converter.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'clock = rths_nodes.nodes.clock_node:main',
            'wec_body = rths_nodes.nodes.wec_body_node:main',
            'rate_transition = rths_nodes.nodes.rate_transition_node:main',
            'mooring = rths_nodes.nodes.mooring_node:main',
            'actuator = rths_nodes.nodes.actuator_node:main',
            'recorder = rths_nodes.nodes.recorder_node:main',
            'composed = rths_nodes.nodes.composed:main',
            'rths = rths_nodes.cli:main',
        ],
    },
)
