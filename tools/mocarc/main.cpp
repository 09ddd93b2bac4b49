#include <cstdio>
int main() { std::puts("mocarc " MOCARC_VERSION); return 0; }
