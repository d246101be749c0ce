"""exo_control: joint references -> motor commands (issue 4). Not implemented yet: this package
holds the layout only, so colcon sees the workspace's final shape."""
