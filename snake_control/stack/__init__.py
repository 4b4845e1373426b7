"""The stack as a program drives it: `launcher` starts and stops its processes, `client` waits
for them and calls them. Bringup and the campaign share both."""
