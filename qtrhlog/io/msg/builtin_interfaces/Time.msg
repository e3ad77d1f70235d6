# Time: seconds and nanoseconds since an epoch.
int32 sec
uint32 nanosec
