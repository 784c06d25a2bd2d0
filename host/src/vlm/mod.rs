//! The local vision-language model that answers the GVQA graph (issue 15). So far: its
//! tokenizer, trained on the generated data's questions, answers and context prompts.

pub mod tokenizer;
