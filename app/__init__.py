"""The desktop viewer (glfw + moderngl + imgui-bundle) on top of the raycaster core."""
