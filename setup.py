from glob import glob

from setuptools import setup

package_name = 'ball_throw'

setup(
    name=package_name,
    version='0.1.0',
    packages=['msg_utils', 'throw_protocols', 'throw_contract', 'throw_sim', 'throw_sim.robots',
              'throw_learner', 'throw_learner.algorithms', 'throw_robot', 'throw_experiments',
              'throw_bag', 'throw_viz', 'throw_system'],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    package_data={'throw_sim': ['arm.xml'], 'throw_sim.robots': ['*.yaml']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ball_throw developers',
    maintainer_email='dev@ball-throw.invalid',
    description='A 2-DoF arm that learns to throw a ball by episodic policy search, on ROS 2.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'throw_sim = throw_sim:main',
            'throw_robot = throw_robot:main',
            'throw_learner = throw_system:learner_main',
            'throw_policy = throw_system:policy_main',
            'throw_record = throw_bag:main',
            'throw_viz = throw_viz:main',
            'throw_replay = throw_bag.replay:main',
            'throw_check = throw_contract.check:main',
            'throw_at = throw_learner.policy_client:main',
            'throw_eval = throw_system.evaluate:main',
            'throw_experiments = throw_experiments.cli:main',
        ],
    },
)
