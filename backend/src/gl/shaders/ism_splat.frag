#version 450 core
in float distance;
layout(location = 0) out float stored;

void main() {
    stored = distance;
}
