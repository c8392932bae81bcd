"""The meshcat viewer: scene, states, camera, offline page, loopback server, screenshot, report section."""
