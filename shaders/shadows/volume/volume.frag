#version 450 core
// Shadow volume faces only count in the stencil; colour writes are off.
void main()
{
}
