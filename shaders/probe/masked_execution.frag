#version 450 core
// How llvmpipe runs control flow (scripts/llvmpipe_masking.py; docs/llvmpipe.md): a fixed block of work,
// `work()`, placed behind one construct (CONSTRUCT) whose condition (CONDITION) holds for all, none or half
// of the pixels. The script times each program over a full-screen triangle and reports its time in units of
// the block run once.
//
// CONSTRUCT: 0 the block once, unconditionally; 1 `if (c) work`; 2 `for (i < (c ? 1 : 0)) work`;
//            3 `for (i < (c ? 2 : 0)) work`; 4 the same count as a do-while behind an `if`;
//            5 `if (!c) return;` then the block; 6 nothing (the empty program: the pass's own floor);
//            7 the same count as a do-while that leaves through a `break` where the count is 0.
// CONDITION: 0 true everywhere (a constant the compiler cannot see); 1 false everywhere, per pixel;
//            2 false everywhere, from a uniform; 3 true on every other column.
#ifndef CONSTRUCT
#define CONSTRUCT 0
#endif
#ifndef CONDITION
#define CONDITION 0
#endif
#ifndef SMALL_BLOCK
#define SMALL_BLOCK 0
#endif

uniform float u_seed;        // 0: keeps the conditions opaque to the compiler
uniform float u_threshold;   // 10 (CONDITION 2 compares u_seed against it)
layout(location = 0) out vec4 out_colour;

float x, y;
float runs = 0.0;  // how often work() ran at this pixel (the output's alpha: tests/test_llvmpipe_masking.py)

// 200 dependent transcendental operations, straight-line (a loop inside it would change what is measured:
// llvmpipe leaves a loop whose lanes are all inactive after one iteration)
#define STEP x = sin(x * 1.01 + y); y = cos(y - x);
#define STEPS_10 STEP STEP STEP STEP STEP STEP STEP STEP STEP STEP
void work()
{
#if SMALL_BLOCK  // the tests': the same control flow around one step
    STEP
#else
    STEPS_10 STEPS_10 STEPS_10 STEPS_10 STEPS_10 STEPS_10 STEPS_10 STEPS_10 STEPS_10 STEPS_10
#endif
    runs += 1.0;
}

bool condition()
{
#if CONDITION == 0
    return gl_FragCoord.x > -1.0 + u_seed;
#elif CONDITION == 1
    return gl_FragCoord.x < -1.0 + u_seed;
#elif CONDITION == 2
    return u_seed > u_threshold;
#else
    return (int(gl_FragCoord.x) & 1) == 0;
#endif
}

void main()
{
    x = gl_FragCoord.x * 0.001;
    y = gl_FragCoord.y * 0.001 + u_seed;
    bool c = condition();
#if CONSTRUCT == 0
    work();
#elif CONSTRUCT == 1
    if (c)
        work();
#elif CONSTRUCT == 2
    for (int i = 0; i < (c ? 1 : 0); ++i)
        work();
#elif CONSTRUCT == 3
    for (int i = 0; i < (c ? 2 : 0); ++i)
        work();
#elif CONSTRUCT == 4
    int n = c ? 2 : 0, i = 0;
    if (n > 0) do {
        work();
    } while (++i < n);
#elif CONSTRUCT == 7
    int n = c ? 2 : 0, i = 0;
    do {
        if (i >= n)
            break;
        work();
    } while (++i < n);
#elif CONSTRUCT == 5
    if (!c) {
        out_colour = vec4(0.0);
        return;
    }
    work();
#endif
    out_colour = vec4(x, y, float(c), runs);
}
