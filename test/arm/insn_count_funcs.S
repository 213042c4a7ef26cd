@ Functions with an exactly predictable dynamic instruction count, for the instruction-counter
@ test (arm.qemu.insn_count_exact, check_insn_count.py). Hand-written Thumb-2 so no compiler
@ version can change the counts. Counts below are instructions issued per call.
    .syntax unified
    .cpu cortex-m4
    .thumb

@ uint32_t mrobs_insn_loop(uint32_t n), n >= 1: returns n + (n-1) + ... + 1.
@   movs (1) + n * {adds, subs, bne} (3n) + mov, bx (2)  =>  3n + 3
    .section .text.mrobs_insn_loop,"ax",%progbits
    .global mrobs_insn_loop
    .type mrobs_insn_loop, %function
    .thumb_func
    .p2align 2
mrobs_insn_loop:
    movs r1, #0
1:  adds r1, r1, r0
    subs r0, r0, #1
    bne 1b
    mov r0, r1
    bx lr
    .size mrobs_insn_loop, . - mrobs_insn_loop

@ uint32_t mrobs_insn_outer(uint32_t n) = mrobs_insn_loop(n) + n, n >= 1.
@   self: push, mov, bl, add, pop = 5;  inclusive: 5 + (3n + 3) = 3n + 8
    .section .text.mrobs_insn_outer,"ax",%progbits
    .global mrobs_insn_outer
    .type mrobs_insn_outer, %function
    .thumb_func
    .p2align 2
mrobs_insn_outer:
    push {r4, lr}
    mov r4, r0
    bl mrobs_insn_loop
    add r0, r0, r4
    pop {r4, pc}
    .size mrobs_insn_outer, . - mrobs_insn_outer

@ uint32_t mrobs_insn_tail(uint32_t n): 0 for n == 0 (conditional return in an IT block), else
@ tail-calls mrobs_insn_loop(n) (B.W: its return goes straight to our caller).
@   n == 0: cmp, it, bxeq (taken) = 3 (self = inclusive)
@   n >= 1: cmp, it, bxeq (condition fails, still issued), b.w = 4 self; inclusive 4 + 3n + 3 = 3n + 7
    .section .text.mrobs_insn_tail,"ax",%progbits
    .global mrobs_insn_tail
    .type mrobs_insn_tail, %function
    .thumb_func
    .p2align 2
mrobs_insn_tail:
    cmp r0, #0
    it eq
    bxeq lr
    b.w mrobs_insn_loop
    .size mrobs_insn_tail, . - mrobs_insn_tail
