"""The stack as a program drives it: `launcher` starts and stops its processes (`processes`:
each node a supervised child, started through `child`), `client` waits for them and calls them.
Bringup and the campaign share all of it."""
